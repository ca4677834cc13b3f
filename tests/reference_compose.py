"""Independent float64 transcription of the paper's eqs. 1-7 (and appendix A.2-A.3) with
numpy.linalg.pinv and scipy's rotations, to check objctrl.compose against. Written from the
paper, not from objctrl: loops over slots, explicit pseudoinverses, arccos angles."""

import numpy as np
from scipy.spatial.transform import Rotation

NULL, POSITION, FORCE, ROTATION = 0, 1, 2, 3


def nullspace(rows):
    """N(U) = I - pinv(U) U; the identity when there are no rows."""
    if not rows:
        return np.eye(3)
    u = np.array(rows, dtype=np.float64)
    return np.eye(3) - np.linalg.pinv(u) @ u


def clip(v, d):
    n = np.linalg.norm(v)
    return v * (min(n, d) / n) if n > 0 else v


def delta_r(r_d, current_axis):
    """acos((R_c u)^T r_d) times the unit vector along (R_c u) x r_d; 0 if undefined."""
    a_n, b_n = np.linalg.norm(current_axis), np.linalg.norm(r_d)
    if a_n < 1e-9 or b_n < 1e-9:
        return np.zeros(3)
    a, b = current_axis / a_n, r_d / b_n
    cross = np.cross(a, b)
    if np.linalg.norm(cross) < 1e-12:
        return np.zeros(3)
    return np.arccos(np.clip(a @ b, -1, 1)) * cross / np.linalg.norm(cross)


def unit(v):
    n = np.linalg.norm(v)
    return v / n if n > 1e-9 else np.zeros(3)


def compose(bank, order, x_c, rot_c, f_c, integral, slot_controller, limit=1000.0,
            cap_stage="error"):
    """Returns (delta6, translation terms (3,3), new integral (3,3)). cap_stage "error"
    caps K delta before projection (the original implementation), "term" caps the
    projected K delta (appendix A.3 as written); the integral term is never capped."""
    kind, target, axis = bank["kind"], bank["target"], np.array([unit(a) for a in bank["axis"]])
    gain, cap, k_i = bank["gain"], bank["cap"], bank["integral_gain"]
    placed_axes, terms, new_integral = [], [], []
    for slot, c in enumerate(order):
        acc = np.zeros(3)
        if kind[c] in (POSITION, FORCE):
            p = np.outer(axis[c], axis[c])
            current = f_c if kind[c] == FORCE else x_c
            err = p @ (target[c] - current)
            if kind[c] == FORCE:
                prev = integral[slot] if slot_controller[slot] == c else np.zeros(3)
                acc = np.clip(prev + err, -limit, limit)
            n = nullspace(placed_axes)
            if cap_stage == "error":
                term = n @ clip(gain[c] * err, cap[c])
            else:
                term = clip(n @ (gain[c] * err), cap[c])
            terms.append(term + n @ (k_i[c] * acc))
            placed_axes.append(axis[c])
        else:
            terms.append(np.zeros(3))
        new_integral.append(acc)
    rotations = [c for c in order if kind[c] == ROTATION][:2]
    rot_total = Rotation.identity()
    if rotations:
        c0 = rotations[0]
        a0 = rot_c @ axis[c0]
        d0 = clip(gain[c0] * delta_r(unit(target[c0]), a0), cap[c0])
        d1 = np.zeros(3)
        if len(rotations) == 2:
            c1 = rotations[1]
            n0 = nullspace([a0])
            d1 = clip(gain[c1] * delta_r(n0 @ unit(target[c1]), n0 @ rot_c @ axis[c1]), cap[c1])
        rot_total = Rotation.from_rotvec(d0) * Rotation.from_rotvec(d1)
    delta = np.concatenate([np.sum(terms, 0), rot_total.as_rotvec()])
    return delta, np.array(terms), np.array(new_integral)
