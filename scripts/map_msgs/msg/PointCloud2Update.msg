uint32 ADD=0
uint32 DELETE=1
std_msgs/Header header
uint32 type          # type of update, one of ADD or DELETE
sensor_msgs/PointCloud2 points
