"""Walking stability controller (paper section 4.2 (1-3), 5.2): K-means stability grading, variable-universe fuzzy control and ADRC of the X and Y COM sliders."""
