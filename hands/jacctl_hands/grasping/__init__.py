"""One grasp pipeline for every MuJoCo hand, in small modules:

* :mod:`.description`: :class:`HandDescription`, the checked description keys;
* :mod:`.scene`: the writing scene of a described hand (model edits included) and the
  compiled :class:`~.scene.GraspScene` the simulations run;
* :mod:`.pads`, :mod:`.tripod`: fingertip pads and the tripod fit;
* :mod:`.settle`: the writing mount, the kinematic pen hold and the squeeze;
* :mod:`.poses`: the settled command-space Jacobian and the grip poses;
* :mod:`.validate`: hold, tilted gravity, sweep, pushes, a model-based circle;
* :mod:`.pipeline`: the search that ties them together and the grasp file;
* :mod:`.described`: the described hand (:class:`~.described.DescribedHand`);
* :mod:`.command`, :mod:`.render`: ``jacctl grasp`` and its pictures.

The public names are exported by :mod:`jacctl_hands.api`.
"""
