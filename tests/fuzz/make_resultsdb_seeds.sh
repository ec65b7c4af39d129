#!/usr/bin/env bash
# Writes tests/fuzz/seeds/resultsdb/*.db (sqlite3 CLI): small results databases, 512-byte
# pages, valid and refused. usage: cd tests/fuzz/seeds/resultsdb && bash ../../make_resultsdb_seeds.sh
set -e
mk() { # NAME SQL
  rm -f "$1"; sqlite3 "$1" "PRAGMA page_size = 512; $2"; }
SCHEMA_FIXED="CREATE TABLE study(id INTEGER PRIMARY KEY CHECK (id = 1), format INTEGER NOT NULL, name TEXT NOT NULL, kind TEXT NOT NULL, study_text TEXT NOT NULL, scenario_text TEXT NOT NULL, hscara_version TEXT NOT NULL, created_utc TEXT NOT NULL, ncases INTEGER, objective TEXT);
CREATE TABLE keys(idx INTEGER PRIMARY KEY, name TEXT NOT NULL, unit TEXT, description TEXT, min REAL, max REAL, log_scale INTEGER);
CREATE TABLE metrics(idx INTEGER PRIMARY KEY, name TEXT NOT NULL, unit TEXT, description TEXT);"
GRID="$SCHEMA_FIXED
CREATE TABLE cases(id INTEGER PRIMARY KEY, status TEXT NOT NULL CHECK (status IN ('ok', 'failed', 'input')), message TEXT, wall_time_s REAL, objective REAL, feasible INTEGER, \"control.joint1.kp\" REAL, \"control.mode\" TEXT, \"peak_torque1\" REAL, \"rms_path_error\" REAL);
INSERT INTO study VALUES(1, 1, 'mixed', 'grid', 'scenario: rig-p2
grid:
  keys:
    control.joint1.kp: [4, 7.3]
    control.mode: [conventional, compensated]
', 'format: 1
solver:
  duration_s: 0.05
', '0.2.0', '2026-12-23T00:00:00Z', 4, NULL);
INSERT INTO keys VALUES(0, 'control.joint1.kp', 'V/rad or A/rad', 'proportional gain', 4, 7.3, 0);
INSERT INTO keys VALUES(1, 'control.mode', '-', 'joint set points', NULL, NULL, 0);
INSERT INTO metrics VALUES(0, 'peak_torque1', 'N m', 'peak |T1|');
INSERT INTO metrics VALUES(1, 'rms_path_error', 'm', 'RMS path error');
INSERT INTO cases VALUES(0, 'ok', NULL, 0.01, NULL, NULL, 4, 'conventional', 208.875898455346, 0.146894195656164);
INSERT INTO cases VALUES(1, 'ok', NULL, 0.01, NULL, NULL, 4, 'compensated', 208.875898455346, 0.146894195656164);
INSERT INTO cases VALUES(2, 'failed', 'diverged at t = 0.01 s', 0.01, NULL, NULL, 7.3, 'conventional', NULL, NULL);
INSERT INTO cases VALUES(3, 'input', 'control.joint1.kp: out of range', 0.0, NULL, NULL, 7.3, 'compensated', NULL, NULL);"
mk valid_grid.db "$GRID
PRAGMA application_id = 1213424738; PRAGMA user_version = 1;"
mk valid_earlier_hscara.db "$GRID"
mk item03_foreign_study_cases.db "CREATE TABLE study(title TEXT); CREATE TABLE cases(x REAL); INSERT INTO study VALUES('mine'); INSERT INTO cases VALUES(1);"
mk item03_other_application.db "$GRID
PRAGMA application_id = 305419896;"
mk item09_missing_metric.db "$GRID
ALTER TABLE cases DROP COLUMN rms_path_error; PRAGMA application_id = 1213424738; PRAGMA user_version = 1;"
mk item10_newline_name.db "$GRID
UPDATE study SET name = 'evil
# x
id,status'; UPDATE cases SET message = 'two
lines, \"quoted\"' WHERE id = 2; UPDATE cases SET \"control.mode\" = 'compensated
0,ok' WHERE id = 1; PRAGMA application_id = 1213424738; PRAGMA user_version = 1;"
mk valid_optimize.db "$SCHEMA_FIXED
CREATE TABLE cases(id INTEGER PRIMARY KEY, status TEXT NOT NULL CHECK (status IN ('ok', 'failed', 'input')), message TEXT, wall_time_s REAL, objective REAL, feasible INTEGER, \"control.joint1.kp\" REAL, \"rms_path_error\" REAL);
INSERT INTO study VALUES(1, 1, 'opt', 'optimize', 'scenario: rig-p2
optimize:
  variables:
    control.joint1.kp: {min: 1, max: 20}
  objective:
    minimize: rms_path_error
', 'format: 1
', '0.2.0', '2026-12-23T00:00:00Z', NULL, '1 x rms_path_error [m], minimised');
INSERT INTO keys VALUES(0, 'control.joint1.kp', 'V/rad or A/rad', 'proportional gain', 1, 20, 1);
INSERT INTO metrics VALUES(0, 'rms_path_error', 'm', 'RMS path error');
INSERT INTO cases VALUES(0, 'ok', NULL, 0.01, 0.2, 1, 4.47, 0.2);
INSERT INTO cases VALUES(1, 'ok', NULL, 0.01, 0.15, 1, 8.1, 0.15);
INSERT INTO cases VALUES(2, 'failed', 'timed out', 0.01, 1e30, 0, 19.5, NULL);
PRAGMA application_id = 1213424738; PRAGMA user_version = 1;"
mk valid_montecarlo_wal.db "$SCHEMA_FIXED
CREATE TABLE cases(id INTEGER PRIMARY KEY, status TEXT NOT NULL CHECK (status IN ('ok', 'failed', 'input')), message TEXT, wall_time_s REAL, objective REAL, feasible INTEGER, \"plant.fluid.bulk_modulus_Pa\" REAL, \"plant.arm.payload_mass_kg\" REAL, \"peak_torque1\" REAL);
INSERT INTO study VALUES(1, 1, 'mc', 'monte_carlo', 'x', 'format: 1
', '0.2.0', '2026-12-23T00:00:00Z', 5, NULL);
INSERT INTO keys VALUES(0, 'plant.fluid.bulk_modulus_Pa', 'Pa', 'bulk modulus', 8e8, 1.4e9, 0);
INSERT INTO keys VALUES(1, 'plant.arm.payload_mass_kg', 'kg', 'payload', 3, 7, 0);
INSERT INTO metrics VALUES(0, 'peak_torque1', 'N m', 'peak |T1|');
INSERT INTO cases VALUES(0, 'ok', NULL, 0.01, NULL, NULL, 9e8, 4.1, 200);
INSERT INTO cases VALUES(1, 'ok', NULL, 0.01, NULL, NULL, 1.1e9, 5.2, 230);
INSERT INTO cases VALUES(2, 'ok', NULL, 0.01, NULL, NULL, 1.3e9, 3.3, 190);
INSERT INTO cases VALUES(3, 'ok', NULL, 0.01, NULL, NULL, 1.0e9, 6.9, 260);
INSERT INTO cases VALUES(4, 'ok', NULL, 0.01, NULL, NULL, 1.2e9, 4.4, 215);
PRAGMA application_id = 1213424738; PRAGMA user_version = 1; PRAGMA journal_mode = WAL;"
rm -f *-wal *-shm
