# The contact sequences the paper reports for its scenarios at given safety factors (Zhang, Lin
# and Hong, Section III; shared/reference/transition-planner-paper.tex). `silvia sweep` marks
# them on its map so that the measured regions can be read against them. Reference data, not
# planner input: nothing here changes a solve.
schema: silvia-paper-sequences/1

scenarios:
  parallel-wall:
    - {s_mu: 1.1,  s_tau: 1.8, sequence: "3-3", note: "nominal"}
    - {s_mu: 1.46, s_tau: 1.8, sequence: "4-2", note: "S_mu about 1.46"}
    - {s_mu: 1.1,  s_tau: 0.85, sequence: "2-4", note: "S_tau about 0.85"}
