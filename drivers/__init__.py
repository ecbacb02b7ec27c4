"""Fleet drivers: the contract the station flies through, and its implementations.

The station imports only the contract from here; implementations (``sim`` in-process,
``crazyflie`` over cflib, ``mavlink`` over pymavlink) are picked by name and imported lazily.
``drivers/sim.py`` is the only module anywhere that imports the ``sim`` package.
"""
