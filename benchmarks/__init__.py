"""legid's benchmarks: speed, memory and accuracy, each measured side by side in one run."""
