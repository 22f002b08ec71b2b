-- Each accepted advised episode keeps the transitions it gave the trainer, and the number of
-- episodes trained when the trainer took them in: a restart that recomputes episodes from a
-- trainer state feeds them again at the same point, so the recomputed episodes are the stored
-- ones, and advice that arrived after the last trainer state is not lost.
ALTER TABLE advice ADD COLUMN transitions_json TEXT;
ALTER TABLE advice ADD COLUMN fed_before_episode INTEGER;
