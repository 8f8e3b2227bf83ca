"""The experiment harness: experiment files, training, test runs, the run pool, summaries, claims, fingerprints, provenance."""
