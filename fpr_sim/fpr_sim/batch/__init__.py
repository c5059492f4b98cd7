"""Batch runs: a sweep's cases and one run per case (`sweep`), the results table (`sweep_table`), the Ray layer and
fpr-sweep (`sweep_runner`), fpr-tune (`tune`) and fpr-robustness (`robustness`), presets over the sweep."""
