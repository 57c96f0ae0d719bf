"""Real laser logs (CARMEN) as nearest-target rings, and the truth the full laser gives."""
