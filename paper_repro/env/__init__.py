"""The maze (layer 2, imports ``core``): ``maze``, the Gymnasium env with its layout from the seed.
"""
