"""MJX environments of the paper's tasks (section 4, appendix B), Brax `Env` interface."""
