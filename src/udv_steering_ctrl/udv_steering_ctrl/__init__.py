"""Fuzzy-PID steady-state steering stability controller (paper section 4.2-2, Table 2) driving the X COM slider."""
