# Parameters DVC tracks. `profile` picks conf/profile/<profile>.yaml (smoke, cpu, paper).
profile: cpu
seed: 0
