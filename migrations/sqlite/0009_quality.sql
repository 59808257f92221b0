-- Measurement quality marks of an evaluation (the API's `quality` object): how far to trust its
-- angles. NULL throughout for evaluations recorded without them (demo, imports, older clients);
-- the application writes all of them or none, except the unconfirmed share, which clients older
-- than that mark do not send (NULL: not recorded).
ALTER TABLE evaluations ADD COLUMN quality_field_rejected_share DOUBLE PRECISION
    CHECK (quality_field_rejected_share BETWEEN 0 AND 1);
ALTER TABLE evaluations ADD COLUMN quality_relative_heading_held_share DOUBLE PRECISION
    CHECK (quality_relative_heading_held_share BETWEEN 0 AND 1);
ALTER TABLE evaluations ADD COLUMN quality_relative_heading_unconfirmed_share DOUBLE PRECISION
    CHECK (quality_relative_heading_unconfirmed_share BETWEEN 0 AND 1);
ALTER TABLE evaluations ADD COLUMN quality_frames_dropped BIGINT
    CHECK (quality_frames_dropped >= 0);
ALTER TABLE evaluations ADD COLUMN quality_frames_dropped_share DOUBLE PRECISION
    CHECK (quality_frames_dropped_share BETWEEN 0 AND 1);
ALTER TABLE evaluations ADD COLUMN quality_mounting_calibrated BIGINT
    CHECK (quality_mounting_calibrated IN (0, 1));
ALTER TABLE evaluations ADD COLUMN quality_heading_held_share DOUBLE PRECISION
    CHECK (quality_heading_held_share BETWEEN 0 AND 1);
ALTER TABLE evaluations ADD COLUMN quality_angle_uncertainty_deg DOUBLE PRECISION
    CHECK (quality_angle_uncertainty_deg BETWEEN 0 AND 180);
