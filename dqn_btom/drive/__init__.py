"""A person in the driver's seat: ``dqn-btom-drive`` serves the embedded world in a browser, the
person's keys are the driver's inputs (dqn_btom/drivers/person.py), and the assistant learns their gap
through the very env, observer, belief and shield the grids evaluate (docs/guide/drive.md)."""
