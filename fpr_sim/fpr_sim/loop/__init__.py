"""The in-process closed loop (`closed_loop`), its error tables (`report`) and fpr-paper-sim (`paper_sim`)."""
