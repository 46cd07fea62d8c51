# A set of vertebra models, ordered cranial -> caudal (C1 first).

# header.frame_id: the world frame every vertebra is expressed in (e.g. "xray_world");
# header.stamp: the acquisition the models belong to (zero for models not tied to one).
std_msgs/Header header

# The vertebrae, cranial -> caudal; each element's header repeats frame_id and stamp.
VertebraModel[] vertebrae
