"""Pure-JAX PPO over the paper's action spaces (section 3.3, appendix C)."""
