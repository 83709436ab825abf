"""Design studies: feasibility, sizing by inversion, robustness and Monte Carlo, tolerances, compliance, and their figures."""
