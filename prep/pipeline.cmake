# run_prep: the whole pipeline behind vessel-prep (added once every stage's header exists).
