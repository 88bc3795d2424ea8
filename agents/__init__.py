"""Learned residual agents (Stable-Baselines3) on top of the papers' classical controllers.

``agents.train.train`` trains one from its recipe (``agents/hyperparams/<algo>.yml``, read by
``agents.recipes``), ``agents.multiseed.train_seeds`` trains several training seeds,
``agents.load.load_agent`` loads a full model back with its JSON sidecar. Stable-Baselines3
and torch are the ``train`` extra; nothing is imported here, so ``import agents`` stays cheap
(import the submodules).
"""
