"""The paper's experiments (section 4) and its published results (Tables 3-9), for comparison."""

# the paper's experiments (section 4): Nseg cases, precisions, fixed parameters
PAPER = {
    "first": dict(
        cases=[(2, 2), (5, 5), (20, 10), (100, 50)],
        precisions=[0.05, 0.01, 0.005],
        params=dict(cells=(200, 100), area_min=0.05, percent_subd=0.30),
    ),
    "second": dict(
        cases=[(20, 10), (60, 30), (100, 50), (140, 70)],
        precisions=[0.05, 0.01, 0.005],
        params=dict(cells=(200, 100), area_min=0.05, percent_subd=0.30),
    ),
    "mask": dict(
        cases=[(25, 25), (80, 80), (100, 100), (200, 200)],
        precisions=[0.5, 0.1, 0.05],
        params=dict(cells=(100, 100), area_min=0.05, percent_subd=0.20),
    ),
}
# the paper's triangle counts (Tables 3, 7, 9) and reductions (Tables 4, 8), for comparison
PAPER_TRIANGLES = {
    "first": {0.05: [6195, 5923, 4992, 10190], 0.01: [29093, 28889, 24026, 23090], 0.005: [58108, 55641, 47874, 47567]},
    "second": {
        0.05: [9810, 9448, 10743, 17101],
        0.01: [44220, 42974, 43700, 41250],
        0.005: [103595, 100224, 99332, 98439],
    },
    "mask": {0.5: [7319, 13429, 18969, 61911], 0.1: [30203, 29932, 32375, 68919], 0.05: [60988, 57441, 58432, 83125]},
}
PAPER_REDUCTION = {"first": [76.76, 77.43, 80.85, 80.97], "second": [72.54, 73.43, 73.97, 73.90]}
PAPER_TIME = {
    "first": {0.05: [55, 39, 21, 1], 0.01: [74, 58, 37, 10], 0.005: [102, 80, 53, 27]},
    "second": {0.05: [43, 18, 7, 3], 0.01: [74, 52, 37, 26], 0.005: [161, 138, 115, 99]},
    "mask": {0.5: [28, 7, 5, 0], 0.1: [69, 24, 22, 19], 0.05: [106, 55, 52, 43]},
}
