"""
Where the configured joints stand in a message's joint names (ROS-free).

A JointState or a JointTrajectory names its joints; the package works in the configured
order (``joints``).  Drivers publish the same name list in every message, so the index
tuple is computed once per distinct list and kept.
"""

__all__ = ['JointOrder', 'MissingJoints']


class MissingJoints(KeyError):
    """A name list lacks configured joints, or names one of them more than once."""

    def __init__(self, names, missing, repeated):
        self.names, self.missing, self.repeated = list(names), list(missing), list(repeated)
        parts = []
        if missing:
            parts.append('has no joint ' + ', '.join(repr(j) for j in missing))
        if repeated:
            parts.append('names ' + ', '.join(repr(j) for j in repeated) + ' more than once')
        super().__init__(' and '.join(parts))

    def __str__(self):
        return self.args[0]


class JointOrder:
    """Map joint-name lists onto the configured joint order, one lookup per distinct list."""

    def __init__(self, joints):
        self.joints = tuple(joints)
        self._cache = {}

    def indices(self, names):
        """
        Return the index in ``names`` of each configured joint, in the configured order.

        Other joints in ``names`` are ignored.  Raises MissingJoints when a configured
        joint is absent or appears more than once.
        """
        key = tuple(names)
        found = self._cache.get(key)
        if found is None:
            where = {}
            repeated = []
            for i, name in enumerate(key):
                if name in where and name in self.joints and name not in repeated:
                    repeated.append(name)
                where.setdefault(name, i)
            missing = [j for j in self.joints if j not in where]
            if missing or repeated:
                raise MissingJoints(key, missing, repeated)
            found = self._cache[key] = tuple(where[j] for j in self.joints)
        return found
