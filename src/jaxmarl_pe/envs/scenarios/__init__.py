"""The nine MPE scenarios of the MADDPG paper, one module each; scenarios never import each other."""
