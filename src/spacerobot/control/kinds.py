"""Integer codes that the compiled driver dispatches on, one per controller law (kept in one place)."""

OPEN_LOOP = 0
PD = 1
SMC = 2
MBFT = 3
NNFT = 4
PNN = 5

#: status codes a controller kernel may return from one evaluation
OK = 0
OUTSIDE_FUNNEL = 1  #: the barrier's feasible set was left (g <= 0) at this stage
