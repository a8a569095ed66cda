"""retarget: turn human fall motion capture into low-damage robot fall sequences.

Pipeline: BVH → human Motion → whole-body IK → FallSequence → MuJoCo simulation → damage score.
"""



__version__ = "0.1.0"
