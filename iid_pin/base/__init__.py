"""Lowest layer: errors, strict TOML tables with did-you-mean, safe expressions, atomic writes."""
