"""The paper's grid (``make reproduce``): train, evaluate, report Figures 4, 5 and Table 1 beside
the paper's."""
