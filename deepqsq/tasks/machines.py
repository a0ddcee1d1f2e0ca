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

WATER: dict[str, str] = {
    "t1": """\
1 # initial state
[2] # terminal state
(0,0,'!b',ConstantRewardFunction(0))
(0,2,'b',ConstantRewardFunction(1))
(1,1,'!a',ConstantRewardFunction(0))
(1,0,'a',ConstantRewardFunction(0))
""",
    "t2": """\
1 # initial state
[2] # terminal state
(0,0,'!d',ConstantRewardFunction(0))
(0,2,'d',ConstantRewardFunction(1))
(1,1,'!c',ConstantRewardFunction(0))
(1,0,'c',ConstantRewardFunction(0))
""",
    "t3": """\
1 # initial state
[2] # terminal state
(0,0,'!f',ConstantRewardFunction(0))
(0,2,'f',ConstantRewardFunction(1))
(1,1,'!e',ConstantRewardFunction(0))
(1,0,'e',ConstantRewardFunction(0))
""",
    "t4": """\
1 # initial state
[4] # terminal state
(0,0,'!b&!c',ConstantRewardFunction(0))
(0,6,'b',ConstantRewardFunction(0))
(0,2,'!b&c',ConstantRewardFunction(0))
(1,1,'!a&!c',ConstantRewardFunction(0))
(1,0,'a',ConstantRewardFunction(0))
(1,3,'!a&c',ConstantRewardFunction(0))
(2,2,'!d&!b',ConstantRewardFunction(0))
(2,7,'d',ConstantRewardFunction(0))
(2,5,'!d&b',ConstantRewardFunction(0))
(3,3,'!d&!a',ConstantRewardFunction(0))
(3,8,'d',ConstantRewardFunction(0))
(3,2,'!d&a',ConstantRewardFunction(0))
(5,5,'!d',ConstantRewardFunction(0))
(5,4,'d',ConstantRewardFunction(1))
(6,6,'!c',ConstantRewardFunction(0))
(6,5,'c',ConstantRewardFunction(0))
(7,7,'!b',ConstantRewardFunction(0))
(7,4,'b',ConstantRewardFunction(1))
(8,8,'!a',ConstantRewardFunction(0))
(8,7,'a',ConstantRewardFunction(0))
""",
    "t5": """\
1 # initial state
[4] # terminal state
(0,0,'!d&!e',ConstantRewardFunction(0))
(0,6,'d',ConstantRewardFunction(0))
(0,2,'!d&e',ConstantRewardFunction(0))
(1,1,'!c&!e',ConstantRewardFunction(0))
(1,0,'c',ConstantRewardFunction(0))
(1,3,'!c&e',ConstantRewardFunction(0))
(2,2,'!f&!d',ConstantRewardFunction(0))
(2,7,'f',ConstantRewardFunction(0))
(2,5,'!f&d',ConstantRewardFunction(0))
(3,3,'!f&!c',ConstantRewardFunction(0))
(3,8,'f',ConstantRewardFunction(0))
(3,2,'!f&c',ConstantRewardFunction(0))
(5,5,'!f',ConstantRewardFunction(0))
(5,4,'f',ConstantRewardFunction(1))
(6,6,'!e',ConstantRewardFunction(0))
(6,5,'e',ConstantRewardFunction(0))
(7,7,'!d',ConstantRewardFunction(0))
(7,4,'d',ConstantRewardFunction(1))
(8,8,'!c',ConstantRewardFunction(0))
(8,7,'c',ConstantRewardFunction(0))
""",
    "t6": """\
1 # initial state
[4] # terminal state
(0,0,'!b&!e',ConstantRewardFunction(0))
(0,6,'b',ConstantRewardFunction(0))
(0,2,'!b&e',ConstantRewardFunction(0))
(1,1,'!a&!e',ConstantRewardFunction(0))
(1,0,'a',ConstantRewardFunction(0))
(1,3,'!a&e',ConstantRewardFunction(0))
(2,2,'!f&!b',ConstantRewardFunction(0))
(2,7,'f',ConstantRewardFunction(0))
(2,5,'!f&b',ConstantRewardFunction(0))
(3,3,'!f&!a',ConstantRewardFunction(0))
(3,8,'f',ConstantRewardFunction(0))
(3,2,'!f&a',ConstantRewardFunction(0))
(5,5,'!f',ConstantRewardFunction(0))
(5,4,'f',ConstantRewardFunction(1))
(6,6,'!e',ConstantRewardFunction(0))
(6,5,'e',ConstantRewardFunction(0))
(7,7,'!b',ConstantRewardFunction(0))
(7,4,'b',ConstantRewardFunction(1))
(8,8,'!a',ConstantRewardFunction(0))
(8,7,'a',ConstantRewardFunction(0))
""",
    "t7": """\
1 # initial state
[8] # terminal state
(0,0,'!b&!c&!e',ConstantRewardFunction(0))
(0,12,'b',ConstantRewardFunction(0))
(0,4,'!b&c',ConstantRewardFunction(0))
(0,2,'!b&!c&e',ConstantRewardFunction(0))
(1,1,'!a&!c&!e',ConstantRewardFunction(0))
(1,0,'a',ConstantRewardFunction(0))
(1,5,'!a&c',ConstantRewardFunction(0))
(1,3,'!a&!c&e',ConstantRewardFunction(0))
(2,2,'!b&!c&!f',ConstantRewardFunction(0))
(2,14,'b',ConstantRewardFunction(0))
(2,6,'!b&c',ConstantRewardFunction(0))
(2,17,'!b&!c&f',ConstantRewardFunction(0))
(3,3,'!a&!c&!f',ConstantRewardFunction(0))
(3,2,'a',ConstantRewardFunction(0))
(3,7,'!a&c',ConstantRewardFunction(0))
(3,18,'!a&!c&f',ConstantRewardFunction(0))
(4,4,'!b&!d&!e',ConstantRewardFunction(0))
(4,11,'b',ConstantRewardFunction(0))
(4,21,'!b&d',ConstantRewardFunction(0))
(4,6,'!b&!d&e',ConstantRewardFunction(0))
(5,5,'!a&!d&!e',ConstantRewardFunction(0))
(5,4,'a',ConstantRewardFunction(0))
(5,22,'!a&d',ConstantRewardFunction(0))
(5,7,'!a&!d&e',ConstantRewardFunction(0))
(6,6,'!b&!d&!f',ConstantRewardFunction(0))
(6,13,'b',ConstantRewardFunction(0))
(6,23,'!b&d',ConstantRewardFunction(0))
(6,19,'!b&!d&f',ConstantRewardFunction(0))
(7,7,'!a&!d&!f',ConstantRewardFunction(0))
(7,6,'a',ConstantRewardFunction(0))
(7,24,'!a&d',ConstantRewardFunction(0))
(7,20,'!a&!d&f',ConstantRewardFunction(0))
(9,9,'!f',ConstantRewardFunction(0))
(9,8,'f',ConstantRewardFunction(1))
(10,10,'!e',ConstantRewardFunction(0))
(10,9,'e',ConstantRewardFunction(0))
(11,11,'!d&!e',ConstantRewardFunction(0))
(11,10,'d',ConstantRewardFunction(0))
(11,13,'!d&e',ConstantRewardFunction(0))
(12,12,'!c&!e',ConstantRewardFunction(0))
(12,11,'c',ConstantRewardFunction(0))
(12,14,'!c&e',ConstantRewardFunction(0))
(13,13,'!d&!f',ConstantRewardFunction(0))
(13,9,'d',ConstantRewardFunction(0))
(13,15,'!d&f',ConstantRewardFunction(0))
(14,14,'!c&!f',ConstantRewardFunction(0))
(14,13,'c',ConstantRewardFunction(0))
(14,16,'!c&f',ConstantRewardFunction(0))
(15,15,'!d',ConstantRewardFunction(0))
(15,8,'d',ConstantRewardFunction(1))
(16,16,'!c',ConstantRewardFunction(0))
(16,15,'c',ConstantRewardFunction(0))
(17,17,'!b&!c',ConstantRewardFunction(0))
(17,16,'b',ConstantRewardFunction(0))
(17,19,'!b&c',ConstantRewardFunction(0))
(18,18,'!a&!c',ConstantRewardFunction(0))
(18,17,'a',ConstantRewardFunction(0))
(18,20,'!a&c',ConstantRewardFunction(0))
(19,19,'!b&!d',ConstantRewardFunction(0))
(19,15,'b',ConstantRewardFunction(0))
(19,25,'!b&d',ConstantRewardFunction(0))
(20,20,'!a&!d',ConstantRewardFunction(0))
(20,19,'a',ConstantRewardFunction(0))
(20,26,'!a&d',ConstantRewardFunction(0))
(21,21,'!b&!e',ConstantRewardFunction(0))
(21,10,'b',ConstantRewardFunction(0))
(21,23,'!b&e',ConstantRewardFunction(0))
(22,22,'!a&!e',ConstantRewardFunction(0))
(22,21,'a',ConstantRewardFunction(0))
(22,24,'!a&e',ConstantRewardFunction(0))
(23,23,'!b&!f',ConstantRewardFunction(0))
(23,9,'b',ConstantRewardFunction(0))
(23,25,'!b&f',ConstantRewardFunction(0))
(24,24,'!a&!f',ConstantRewardFunction(0))
(24,23,'a',ConstantRewardFunction(0))
(24,26,'!a&f',ConstantRewardFunction(0))
(25,25,'!b',ConstantRewardFunction(0))
(25,8,'b',ConstantRewardFunction(1))
(26,26,'!a',ConstantRewardFunction(0))
(26,25,'a',ConstantRewardFunction(0))
""",
    "t8": """\
2 # initial state
[9] # terminal state
(0,0,'!c&!d',ConstantRewardFunction(0))
(0,12,'c',ConstantRewardFunction(0))
(0,3,'!c&d',ConstantRewardFunction(0))
(1,1,'!b&!d',ConstantRewardFunction(0))
(1,0,'b',ConstantRewardFunction(0))
(1,4,'!b&d',ConstantRewardFunction(0))
(2,2,'!a&!d',ConstantRewardFunction(0))
(2,1,'a',ConstantRewardFunction(0))
(2,5,'!a&d',ConstantRewardFunction(0))
(3,3,'!c&!e',ConstantRewardFunction(0))
(3,11,'c',ConstantRewardFunction(0))
(3,6,'!c&e',ConstantRewardFunction(0))
(4,4,'!b&!e',ConstantRewardFunction(0))
(4,3,'b',ConstantRewardFunction(0))
(4,7,'!b&e',ConstantRewardFunction(0))
(5,5,'!a&!e',ConstantRewardFunction(0))
(5,4,'a',ConstantRewardFunction(0))
(5,8,'!a&e',ConstantRewardFunction(0))
(6,6,'!c&!f',ConstantRewardFunction(0))
(6,10,'c',ConstantRewardFunction(0))
(6,13,'!c&f',ConstantRewardFunction(0))
(7,7,'!b&!f',ConstantRewardFunction(0))
(7,6,'b',ConstantRewardFunction(0))
(7,14,'!b&f',ConstantRewardFunction(0))
(8,8,'!a&!f',ConstantRewardFunction(0))
(8,7,'a',ConstantRewardFunction(0))
(8,15,'!a&f',ConstantRewardFunction(0))
(10,10,'!f',ConstantRewardFunction(0))
(10,9,'f',ConstantRewardFunction(1))
(11,11,'!e',ConstantRewardFunction(0))
(11,10,'e',ConstantRewardFunction(0))
(12,12,'!d',ConstantRewardFunction(0))
(12,11,'d',ConstantRewardFunction(0))
(13,13,'!c',ConstantRewardFunction(0))
(13,9,'c',ConstantRewardFunction(1))
(14,14,'!b',ConstantRewardFunction(0))
(14,13,'b',ConstantRewardFunction(0))
(15,15,'!a',ConstantRewardFunction(0))
(15,14,'a',ConstantRewardFunction(0))
""",
    "t9": """\
1 # initial state
[0] # terminal state
(1,1,'!a&!b&!c&!d&!e&!f',ConstantRewardFunction(0))
(1,2,'a&!b&!c&!d&!e&!f',ConstantRewardFunction(0))
(2,2,'!a&!b&!c&!d&!e&!f',ConstantRewardFunction(0))
(2,3,'!a&b&!c&!d&!e&!f',ConstantRewardFunction(0))
(3,0,'!a&!b&c&!d&!e&!f',ConstantRewardFunction(1))
(3,3,'!a&!b&!c&!d&!e&!f',ConstantRewardFunction(0))
""",
    "t10": """\
1 # initial state
[0] # terminal state
(1,1,'!a&!b&!c&!d&!e&!f',ConstantRewardFunction(0))
(1,2,'!a&!b&!c&d&!e&!f',ConstantRewardFunction(0))
(2,2,'!a&!b&!c&!d&!e&!f',ConstantRewardFunction(0))
(2,3,'!a&!b&!c&!d&e&!f',ConstantRewardFunction(0))
(3,0,'!a&!b&!c&!d&!e&f',ConstantRewardFunction(1))
(3,3,'!a&!b&!c&!d&!e&!f',ConstantRewardFunction(0))
""",
}
