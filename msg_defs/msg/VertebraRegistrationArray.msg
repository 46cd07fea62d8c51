# Registration results of all vertebrae of one biplanar X-ray pair.

# header.stamp: stamp of the X-ray pair; header.frame_id: the world frame of the results.
std_msgs/Header header

# One result per vertebra, cranial -> caudal.
VertebraRegistration[] registrations
