"""Footprints of a reading, footprint discs of a moving sensor, and the ISMs over them."""
