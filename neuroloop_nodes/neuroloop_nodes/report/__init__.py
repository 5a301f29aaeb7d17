"""The report: one self-contained HTML page per run (curves, decoding, a video of the final policy) and its headless-browser check. Built from a run directory and its bag, on top of the loop."""
