-- The accelerometer-offset mark of an evaluation's quality (the API's
-- `quality.accelerometer_offset_share`): the share of the poses recorded while an IMU held still
-- read gravity more than 5 % off 1 g (the glove switched on far from level). NULL for
-- evaluations recorded without marks and for clients older than this mark (not recorded).
ALTER TABLE evaluations ADD COLUMN quality_accelerometer_offset_share DOUBLE PRECISION
    CHECK (quality_accelerometer_offset_share BETWEEN 0 AND 1);
