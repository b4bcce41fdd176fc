"""The world: vehicle dynamics, thrusters, environment, nets and sensor models.

It knows the truth. Nothing in :mod:`netpen.brain` may import it.
"""
