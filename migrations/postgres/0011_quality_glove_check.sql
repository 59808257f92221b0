-- The glove-check mark of an evaluation's quality (the API's `quality.glove_checked`): 1 when
-- both sensors had been seen still in all six poses of the glove check (the accelerometer offset
-- estimated in every direction), 0 when not. NULL for evaluations recorded without marks and for
-- clients older than this mark (not recorded).
ALTER TABLE evaluations ADD COLUMN quality_glove_checked BIGINT
    CHECK (quality_glove_checked IN (0, 1));
