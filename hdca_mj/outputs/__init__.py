"""What the harness and the studies write for people: reports, plots, videos."""
