"""The simulation side of the package: the study (study.py), the run folder's contract
(layout.py), the scene (drum.py, packing.py, scene.py), the run (run_study.py and the modules it
drives) and the contact law (contact_law/). Modules that touch YADE import it inside their
functions or are run by the launcher (yade_scripts/yade); study.py, layout.py, runlock.py and
slurm_array.py are plain Python, which the analysis and the tests import too."""
