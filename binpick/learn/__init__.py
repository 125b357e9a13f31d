"""The learning wing: training scenes and grasp trials from the simulator, GraspVDN's and the quality net's
training, and the learning round in resumable stages; one module (scene_file) owns the scene file's layout."""
