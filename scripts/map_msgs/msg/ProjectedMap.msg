nav_msgs/OccupancyGrid map
float64 min_z
float64 max_z