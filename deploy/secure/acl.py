"""The router's access control list, built from the role table (``deploy.secure.roles``).

Zenoh 1.10's ACL is checked by the router on each link: ``ingress`` is what a session sends in,
``egress`` what the router sends out to it. A session is matched to a role by its user name
*and* the common name of its client certificate (mutual TLS), both the role's name. Per role:

- publishing a topic: ``put`` in (ingress); every subscriber declaration of the robot goes out
  to it (egress ``declare_subscriber``): Zenoh drops a put on the writer's side when it knows
  of no matching subscriber, and a wildcard subscription (``*/health``, ``**``) is not
  included in a rule naming the published keys;
- reading a topic: declaring the subscriber (ingress) and receiving its puts (egress ``put``).
  The put's own key is checked, so a subscriber on ``humanfollow/<robot>/**`` still gets only
  the topics the role may read;
- answering a queryable: declaring it (ingress), the queries (egress), its replies (ingress);
- asking a queryable: the query (ingress), the replies (egress), the queryable's declaration
  (egress, for matching);
- its own ``<role>/health`` (put) and ``<role>/alive`` token, and seeing every ``*/alive``.

Anything else is denied (``default_permission: deny``).
"""

from __future__ import annotations

from typing import Any

from deploy.secure.roles import ROLES, Role, role_keys
from shared.keys import Keys

Json = dict[str, Any]


def _rule(rule_id: str, flow: str, messages: list[str], key_exprs: list[str]) -> Json:
    return {"id": rule_id, "permission": "allow", "flows": [flow], "messages": messages,
            "key_exprs": sorted(set(key_exprs))}


def role_rules(keys: Keys, role: Role) -> list[Json]:
    """The allow rules of one role (ids prefixed with the role's name)."""
    name = role.name
    puts = [*role_keys(keys, role, role.puts), keys.health(name).key]
    reads = role_keys(keys, role, role.reads)
    rules = [
        _rule(f"{name}/put", "ingress", ["put"], puts),
        # every subscriber declaration of the robot, wildcards included: a publisher that is not
        # told of the monitor's */health or the recorder's ** drops its puts (Zenoh filters on
        # the writer's side), and a rule on the published keys alone does not include them
        _rule(f"{name}/see-subscribers", "egress", ["declare_subscriber"], [keys.everything]),
        _rule(f"{name}/token", "ingress", ["liveliness_token"], [keys.alive(name)]),
        _rule(f"{name}/watch-alive", "ingress", ["declare_liveliness_subscriber", "liveliness_query"],
              [keys.all_alive]),
        _rule(f"{name}/see-alive", "egress", ["liveliness_token", "reply"], [keys.all_alive]),
    ]
    if reads:
        rules += [_rule(f"{name}/subscribe", "ingress", ["declare_subscriber"], reads),
                  _rule(f"{name}/receive", "egress", ["put"], reads)]
    served = role_keys(keys, role, role.serves)
    if served:
        rules += [_rule(f"{name}/serve", "ingress", ["declare_queryable", "reply"], served),
                  _rule(f"{name}/serve-queries", "egress", ["query"], served)]
    asked = role_keys(keys, role, role.asks)
    if asked:
        rules += [_rule(f"{name}/ask", "ingress", ["query"], asked),
                  _rule(f"{name}/ask-replies", "egress", ["reply", "declare_queryable"], asked)]
    return rules


def access_control(robot_id: str, roles: tuple[Role, ...] = ROLES) -> Json:
    """The ``access_control`` section of the router's configuration."""
    keys = Keys(robot_id)
    rules: list[Json] = []
    subjects: list[Json] = []
    policies: list[Json] = []
    for role in roles:
        if not role.client:
            continue
        own = role_rules(keys, role)
        rules += own
        subjects.append({"id": role.name, "usernames": [role.name], "cert_common_names": [role.name]})
        policies.append({"id": role.name, "rules": [rule["id"] for rule in own], "subjects": [role.name]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}
