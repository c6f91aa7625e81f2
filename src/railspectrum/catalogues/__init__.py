"""Built-in tool catalogues (TOML; ``railspectrum tools --example``)."""
