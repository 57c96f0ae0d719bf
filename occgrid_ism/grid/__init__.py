"""The fusion grid: cell geometry, dense and tiled log-odds storage, nav2 map files."""
