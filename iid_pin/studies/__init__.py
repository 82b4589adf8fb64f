"""Studies built on the product: benchmarks, the Moco harness, method comparisons."""
