"""Robot rendering: the arm + DexH13 MuJoCo scene (:mod:`.robot`), per-frame arm IK (:mod:`.arm_ik`), and the
headless camera renderer and painting that draw that scene (:mod:`.camera`, :mod:`.paint`), and the objects'
appearance there (:mod:`.appearance`)."""
