"""Writers of a simulation run: glTF 2.0 (skinned humans, objects, animation) and BVH."""
