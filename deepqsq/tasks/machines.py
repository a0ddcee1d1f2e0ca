"""The task machines of the Reward Machines benchmark, as published (data).

Text of the files ``envs/grids/reward_machines/office/t1.txt`` ... ``t4.txt``,
``envs/grids/reward_machines/craft/t1.txt`` ... ``t10.txt`` and
``envs/water/reward_machines/t1.txt`` ... ``t10.txt`` of the repository
RodrigoToroIcarte/reward_machines (Toro Icarte et al., JAIR 2022), in the published
letters (Office: ``e`` mail, ``f`` coffee, ``g`` office, ``n`` plant). Office ``t4`` is
the patrol ``a, b, c, d`` of the map after the repository's 2021 fix (the same route as
the paper's ``a, d, c, b`` on the map before it, which swapped ``b`` and ``d``).
"""

from __future__ import annotations

OFFICE: dict[str, str] = {
    "t1": """\
0 # initial state
[2] # terminal state
(0,0,'!f&!n',ConstantRewardFunction(0))
(0,1,'f&!n',ConstantRewardFunction(0))
(1,1,'!g&!n',ConstantRewardFunction(0))
(1,2,'g&!n',ConstantRewardFunction(1))
""",
    "t2": """\
0 # initial state
[2] # terminal state
(0,0,'!e&!n',ConstantRewardFunction(0))
(0,1,'e&!n',ConstantRewardFunction(0))
(1,1,'!g&!n',ConstantRewardFunction(0))
(1,2,'g&!n',ConstantRewardFunction(1))
""",
    "t3": """\
0 # initial state
[1] # terminal state
(0,0,'!e&!f&!n',ConstantRewardFunction(0))
(0,2,'e&!n',ConstantRewardFunction(0))
(0,3,'!e&f&!n',ConstantRewardFunction(0))
(2,2,'!f&!n',ConstantRewardFunction(0))
(2,4,'f&!n',ConstantRewardFunction(0))
(3,3,'!e&!n',ConstantRewardFunction(0))
(3,4,'e&!n',ConstantRewardFunction(0))
(4,1,'g&!n',ConstantRewardFunction(1))
(4,4,'!g&!n',ConstantRewardFunction(0))
""",
    "t4": """\
0 # initial state
[4] # terminal state
(0,0,'!a&!n',ConstantRewardFunction(0))
(0,1,'a&!n',ConstantRewardFunction(0))
(1,1,'!b&!n',ConstantRewardFunction(0))
(1,2,'b&!n',ConstantRewardFunction(0))
(2,2,'!c&!n',ConstantRewardFunction(0))
(2,3,'c&!n',ConstantRewardFunction(0))
(3,3,'!d&!n',ConstantRewardFunction(0))
(3,4,'d&!n',ConstantRewardFunction(1))
""",
}

CRAFT: dict[str, str] = {
    "t1": """\
0 # initial state
[2] # terminal state
(0,0,'!a',ConstantRewardFunction(0))
(0,1,'a',ConstantRewardFunction(0))
(1,1,'!b',ConstantRewardFunction(0))
(1,2,'b',ConstantRewardFunction(1))
""",
    "t2": """\
0 # initial state
[2] # terminal state
(0,0,'!a',ConstantRewardFunction(0))
(0,1,'a',ConstantRewardFunction(0))
(1,1,'!c',ConstantRewardFunction(0))
(1,2,'c',ConstantRewardFunction(1))
""",
    "t3": """\
0 # initial state
[2] # terminal state
(0,0,'!d',ConstantRewardFunction(0))
(0,1,'d',ConstantRewardFunction(0))
(1,1,'!e',ConstantRewardFunction(0))
(1,2,'e',ConstantRewardFunction(1))
""",
    "t4": """\
0 # initial state
[2] # terminal state
(0,0,'!d',ConstantRewardFunction(0))
(0,1,'d',ConstantRewardFunction(0))
(1,1,'!b',ConstantRewardFunction(0))
(1,2,'b',ConstantRewardFunction(1))
""",
    "t5": """\
0 # initial state
[1] # terminal state
(0,0,'!a&!f',ConstantRewardFunction(0))
(0,2,'f',ConstantRewardFunction(0))
(0,3,'a',ConstantRewardFunction(0))
(2,2,'!a',ConstantRewardFunction(0))
(2,4,'a',ConstantRewardFunction(0))
(3,3,'!f',ConstantRewardFunction(0))
(3,4,'f',ConstantRewardFunction(0))
(4,1,'e',ConstantRewardFunction(1))
(4,4,'!e',ConstantRewardFunction(0))
""",
    "t6": """\
0 # initial state
[2] # terminal state
(0,0,'!a&!d',ConstantRewardFunction(0))
(0,1,'a',ConstantRewardFunction(0))
(0,4,'d',ConstantRewardFunction(0))
(1,1,'!b&!d',ConstantRewardFunction(0))
(1,3,'b',ConstantRewardFunction(0))
(1,5,'d',ConstantRewardFunction(0))
(3,3,'!d',ConstantRewardFunction(0))
(3,6,'d',ConstantRewardFunction(0))
(4,4,'!a',ConstantRewardFunction(0))
(4,5,'a',ConstantRewardFunction(0))
(5,5,'!b',ConstantRewardFunction(0))
(5,6,'b',ConstantRewardFunction(0))
(6,2,'c',ConstantRewardFunction(1))
(6,6,'!c',ConstantRewardFunction(0))
""",
    "t7": """\
0 # initial state
[2] # terminal state
(0,0,'!a&!f',ConstantRewardFunction(0))
(0,1,'a',ConstantRewardFunction(0))
(0,4,'f',ConstantRewardFunction(0))
(1,1,'!c&!f',ConstantRewardFunction(0))
(1,3,'c',ConstantRewardFunction(0))
(1,5,'f',ConstantRewardFunction(0))
(3,3,'!f',ConstantRewardFunction(0))
(3,6,'f',ConstantRewardFunction(0))
(4,4,'!a',ConstantRewardFunction(0))
(4,5,'a',ConstantRewardFunction(0))
(5,5,'!c',ConstantRewardFunction(0))
(5,6,'c',ConstantRewardFunction(0))
(6,2,'b',ConstantRewardFunction(1))
(6,6,'!b',ConstantRewardFunction(0))
""",
    "t8": """\
0 # initial state
[1] # terminal state
(0,0,'!a&!f',ConstantRewardFunction(0))
(0,2,'a',ConstantRewardFunction(0))
(0,3,'f',ConstantRewardFunction(0))
(2,2,'!f',ConstantRewardFunction(0))
(2,4,'f',ConstantRewardFunction(0))
(3,3,'!a',ConstantRewardFunction(0))
(3,4,'a',ConstantRewardFunction(0))
(4,1,'c',ConstantRewardFunction(1))
(4,4,'!c',ConstantRewardFunction(0))
""",
    "t9": """\
0 # initial state
[1] # terminal state
(0,0,'!a&!f',ConstantRewardFunction(0))
(0,2,'f',ConstantRewardFunction(0))
(0,3,'a',ConstantRewardFunction(0))
(2,2,'!a',ConstantRewardFunction(0))
(2,4,'a',ConstantRewardFunction(0))
(3,3,'!f',ConstantRewardFunction(0))
(3,4,'f',ConstantRewardFunction(0))
(4,4,'!e',ConstantRewardFunction(0))
(4,5,'e',ConstantRewardFunction(0))
(5,1,'g',ConstantRewardFunction(1))
(5,5,'!g',ConstantRewardFunction(0))
""",
    "t10": """\
0 # initial state
[2] # terminal state
(0,0,'!a&!f',ConstantRewardFunction(0))
(0,1,'a',ConstantRewardFunction(0))
(0,4,'f',ConstantRewardFunction(0))
(1,1,'!c&!f',ConstantRewardFunction(0))
(1,3,'c',ConstantRewardFunction(0))
(1,5,'f',ConstantRewardFunction(0))
(3,3,'!f',ConstantRewardFunction(0))
(3,6,'f',ConstantRewardFunction(0))
(4,4,'!a',ConstantRewardFunction(0))
(4,5,'a',ConstantRewardFunction(0))
(5,5,'!c',ConstantRewardFunction(0))
(5,6,'c',ConstantRewardFunction(0))
(6,6,'!b',ConstantRewardFunction(0))
(6,7,'b',ConstantRewardFunction(0))
(7,2,'h',ConstantRewardFunction(1))
(7,7,'!h',ConstantRewardFunction(0))
""",
}
