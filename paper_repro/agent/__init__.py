"""The DQN and its training loops (layer 3, imports ``env``, ``store``, ``core``): the network
(``qnet``), replay memory (``replay``), the update schedules (``schedules``: ``EveryN``, ``Lazy``,
``Rate``), exploration (``exploration``), the maze loop (``trainer``, ``numerics``, ``warm``), the
Gymnasium loop (``gym_trainer``), the greedy policy (``policy``), the schedule inside SB3 (``sb3``)
and the numpy oracle the compiled trainer is checked against (``oracle``).
"""
