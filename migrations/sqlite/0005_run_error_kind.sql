-- Why a failed run failed, where that decides what can be done with it: 'storage' (the
-- database could not be written: disk full, an I/O error) means the run can be resumed
-- from its last trainer state once the storage is back. NULL for every other run. No
-- CHECK, so that a later kind needs no table rebuild; the db crate rejects unknown text.
ALTER TABLE runs ADD COLUMN error_kind TEXT;
