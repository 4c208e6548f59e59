"""The RoboBee flapping wing: its model, family, aerodynamics, paper formulation, drawing,
measured-data loaders, kinematics, mechanism synthesis and datasets."""
