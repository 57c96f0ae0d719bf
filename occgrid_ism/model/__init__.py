"""The sensor model (eq 7-16), its presets, which readings carry evidence, the ISM prior."""
