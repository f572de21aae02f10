# The tuned gains of `ptos tune` on the PMSM (doc/tuning.md), written by
#   ptos tune --plant pmsm --out config/ptos_tuned_pmsm.yaml --max-time 1500
# from the paper's gains (no --config): 60 scenarios (pi..16pi x b_plant/b 0.75/1/1.25 x load
# 0/rated x input delay 0/0.7 ms, rig encoder), 173 evaluations until Nelder-Mead converged
# (309 s on a 2-core machine; the default --max-time 270 may stop earlier on a loaded one).
# Only zeta, y_l, alpha, omega_o are tuned (v_max = inf: k_p unused). `ptos demo --only tuned`
# runs these beside the paper's gains. Use it as the last --config of `ptos run`.
# ptos tune --plant pmsm: worst settling ratio 1.6003 -> 1.3012
/**/controller:
  ros__parameters:
    b: 1120.0
    u_max: 1.5
    zeta: 0.6205813083783264
    y_l: 0.05956973192149546
    alpha: 0.5947610201604995
    T: 0.002
    omega_o: 302.7854274011363
    v_max: .inf
    k_p: 0.1
    observer: zoh
    current_limit: 2.7
    input_delay: 0.0
    tau_i: 0.0
