"""
Where a tuning study is kept: opening an Optuna storage URL, and storing trials fast.

Optuna's ``Study.add_trials`` stores a finished trial through ``RDBStorage`` one
statement at a time: a lookup of the trial and of the parameter's earlier distribution
for every parameter and attribute, and a commit per trial.  For a trial of the
torque-limit space (19 parameters, about 12 attributes) that cost about 95 ms on this
machine, against about 14 ms to simulate it, so the storage decided how many trials a
15-minute session ran.  :func:`add_trials` writes a batch of finished trials in one
transaction through Optuna's own table models instead.  The rows are what Optuna writes
(``test_study_storage`` loads both back and compares every field); numbers are given
under the same study-row lock Optuna takes, so workers sharing one storage still get
distinct, gap-free trial numbers.  The table models are not Optuna's public API: a
storage other than RDBStorage, or an Optuna whose models lack what this needs, takes
the public path.
"""

import json
import warnings

from cnf_fuzzy_ros.params.schema import ConfigError


def open_storage(url):
    """Open an Optuna storage URL; ConfigError (one line) when it cannot be opened."""
    import optuna
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter('ignore')
            storage = optuna.storages.RDBStorage(url)
            storage.get_all_studies()       # touch it: a bad URL fails here, not later
            if storage.engine.dialect.name == 'sqlite' and \
                    storage.engine.url.database not in (None, '', ':memory:'):
                _fast_sqlite(storage.engine)
    except Exception as error:              # noqa: B902 - SQLAlchemy raises many kinds
        first = (str(error).strip().splitlines() or [type(error).__name__])[0]
        raise ConfigError([f'--storage {url}: cannot be opened ({first[:160]})']) from None
    return storage


def _fast_sqlite(engine):
    """
    Commit to SQLite without an fsync per statement: WAL journal, synchronous NORMAL.

    Optuna commits every suggested parameter and attribute; at ~18 ms per synchronous
    commit on this machine's disk that was most of a trial's time.  With WAL and NORMAL
    a crash of the machine (not of the process) may lose the last trials, never the file.
    """
    from sqlalchemy import event

    def pragmas(connection, _record):
        cursor = connection.cursor()
        cursor.execute('PRAGMA synchronous=NORMAL')
        cursor.close()
    event.listen(engine, 'connect', pragmas)
    engine.dispose()                        # connections made from now on get the pragma
    with engine.connect() as connection:
        connection.exec_driver_sql('PRAGMA journal_mode=WAL')


def _rdb_backend(study):
    """Return the RDBStorage under ``study`` (Optuna wraps it in a cache), or None."""
    import optuna
    storage = study._storage
    storage = getattr(storage, '_backend', storage)
    return storage if isinstance(storage, optuna.storages.RDBStorage) else None


def _table_models():
    """Return Optuna's RDB table models, or None when this Optuna lacks what is used."""
    try:
        from optuna.storages._rdb import models
    except ImportError:
        return None
    needed = ('StudyModel', 'TrialModel', 'TrialParamModel', 'TrialValueModel',
              'TrialUserAttributeModel', 'TrialSystemAttributeModel',
              'TrialIntermediateValueModel')
    return models if all(hasattr(models, name) for name in needed) else None


def add_trials(study, trials):
    """
    Store finished ``trials`` (FrozenTrials) in ``study`` in one transaction.

    Each gets the next trial number of the stored study, as ``Study.add_trials`` gives
    it.  Off an RDBStorage (or with table models this code does not know) it is
    ``study.add_trials``.
    """
    trials = list(trials)
    backend, models = _rdb_backend(study), _table_models()
    if not trials or backend is None or models is None:
        study.add_trials(trials)
        return
    for trial in trials:
        if not trial.state.is_finished():
            raise ValueError(f'trial {trial.number} is not finished ({trial.state.name})')
    from optuna.distributions import distribution_to_json
    from sqlalchemy import func
    session = backend.scoped_session()
    try:
        study_id = study._study_id
        # the lock Optuna's own trial creation takes (a no-op on SQLite, whose write
        # transaction serialises the writers anyway)
        models.StudyModel.find_or_raise_by_id(study_id, session, for_update=True)
        rows = []
        for trial in trials:
            row = models.TrialModel(study_id=study_id, number=None, state=trial.state,
                                    datetime_start=trial.datetime_start,
                                    datetime_complete=trial.datetime_complete)
            row.params = [models.TrialParamModel(
                param_name=name,
                param_value=trial.distributions[name].to_internal_repr(value),
                distribution_json=distribution_to_json(trial.distributions[name]))
                for name, value in trial.params.items()]
            values = trial.values or []
            row.values = []
            for objective, value in enumerate(values):
                stored, kind = models.TrialValueModel.value_to_stored_repr(value)
                row.values.append(models.TrialValueModel(objective=objective, value=stored,
                                                         value_type=kind))
            row.user_attributes = [models.TrialUserAttributeModel(
                key=key, value_json=json.dumps(value))
                for key, value in trial.user_attrs.items()]
            row.system_attributes = [models.TrialSystemAttributeModel(
                key=key, value_json=json.dumps(value))
                for key, value in trial.system_attrs.items()]
            intermediate = models.TrialIntermediateValueModel
            row.intermediate_values = []
            for step, value in trial.intermediate_values.items():
                stored, kind = intermediate.intermediate_value_to_stored_repr(value)
                row.intermediate_values.append(intermediate(
                    step=step, intermediate_value=stored, intermediate_value_type=kind))
            rows.append(row)
        session.add_all(rows)
        session.flush()                     # assigns trial_id, in the order added
        first = min(row.trial_id for row in rows)
        earlier = session.query(func.count(models.TrialModel.trial_id)).filter(
            models.TrialModel.study_id == study_id,
            models.TrialModel.trial_id < first).scalar()
        for number, row in enumerate(sorted(rows, key=lambda r: r.trial_id), earlier):
            row.number = number
        session.commit()
    except Exception:
        session.rollback()
        raise
    finally:
        session.close()
