"""hydronet's own optimisers, written as pymoo algorithms (one per module)."""
