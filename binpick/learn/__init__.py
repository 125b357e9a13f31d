"""Data for learning: training scenes (scenes) and grasp trials (trials), built in resumable stages."""
