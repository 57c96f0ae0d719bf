"""Map quality against ground truth, navigation metrics, the nav2 baseline, map pictures."""
