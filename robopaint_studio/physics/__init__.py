"""Physics check: replay a retargeted DexH13 with the episode's object in MuJoCo and measure whether the grasp
holds (object deviation, success, the paper's contact error, penetration, pad agreement).

    result = retarget_episode(episode)                 # robopaint_studio.retarget
    check = check_physics(episode, result)             # a PhysicsCheck
    check.success, check.summary()["sim_contact_error_mean_mm"]

Modules: :mod:`.params` (:class:`PhysicsParams`, from a preset's ``[physics]`` table), :mod:`.collision`
(convex pieces of object meshes, cached), :mod:`.scene` (the MuJoCo scene), :mod:`.replay` (stepping it
along the episode), :mod:`.measures` (the measures and the success rule), :mod:`.result`
(:class:`PhysicsCheck`), :mod:`.check` (:func:`check_physics`, the one entry point).
"""
