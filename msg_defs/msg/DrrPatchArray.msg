# All DRR patches computed from one biplanar X-ray pair.

# header.stamp: stamp of the X-ray pair; header.frame_id: the world frame of the camera infos.
std_msgs/Header header

# One patch per (vertebra, view), vertebrae cranial -> caudal.
DrrPatch[] patches
