"""`tether tune`: a hyperparameter search on Optuna over real `tether run` processes (docs/tuning.md)."""
