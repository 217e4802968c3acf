# no guide: RSActor (explorer=random) and value=total need none
defaults:
  - base_none
  - _self_
