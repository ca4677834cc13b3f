"""The block family (paper section 4, appendices B.1-B.2): a square block robot on a table
seen from above, among walls. `base` holds what both tasks share (settings, scene, control
loop, wall controllers), `fit` and `push` the two tasks, `layouts` the walls of every
configuration (`configurations/*.json`), `xmls/` the scene's MJCF.
"""
